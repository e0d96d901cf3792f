# expect: the stages form a cycle
# expect: remove one of these inputs
plugin_paths: [../toys/kf_toys]
stages:
  a: {uses: toy/scale, inputs: {x: c}}
  b: {uses: toy/scale, inputs: {x: a}}
  c: {uses: toy/scale, inputs: {x: b}}
