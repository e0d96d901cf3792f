# expect: stage 'src' (toy/source) has no output 'dat'
# expect: did you mean src.data?
# line: 8
plugin_paths: [../toys/kf_toys]
stages:
  src: {uses: toy/source}
  scale:
    inputs: {x: src.dat}
    uses: toy/scale
