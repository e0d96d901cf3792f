# expect: input 'x' refers to unknown stage 'scr'
# expect: did you mean 'src'?
# line: 10
plugin_paths: [../toys/kf_toys]
stages:
  src: {uses: toy/source}
  scale:
    uses: toy/scale
    inputs:
      x: scr
