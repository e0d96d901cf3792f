# expect: parameter 'shape' = 'round' is not one of ['flat', 'ramp']
# expect: use one of 'flat', 'ramp'
# line: 8
plugin_paths: [../toys/kf_toys]
stages:
  const:
    uses: toy/constant
    params: {shape: round}
