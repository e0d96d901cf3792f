# expect: duplicate key 'src' (first defined on line 5)
# line: 7
plugin_paths: [../toys/kf_toys]
stages:
  src: {uses: toy/source}
  scale: {uses: toy/scale, inputs: {x: src}}
  src: {uses: toy/source, params: {n: 3}}
