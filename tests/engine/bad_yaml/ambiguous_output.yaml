# expect: stage 'split' (toy/split) has several outputs
# expect: name one: split.low, split.high
# line: 10
plugin_paths: [../toys/kf_toys]
stages:
  src: {uses: toy/source}
  split: {uses: toy/split, inputs: {x: src}}
  scale:
    uses: toy/scale
    inputs: {x: split}
