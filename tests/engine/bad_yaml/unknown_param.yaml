# expect: unknown parameter 'gian'
# expect: did you mean 'gain'?
# line: 10
plugin_paths: [../toys/kf_toys]
stages:
  src: {uses: toy/source}
  scale:
    uses: toy/scale
    inputs: {x: src}
    params: {gian: 2.0}
