# expect: required input 'x' is not connected
# expect: add 'x: STAGE_ID' under inputs
# line: 6
plugin_paths: [../toys/kf_toys]
stages:
  scale: {uses: toy/scale, params: {gain: 2.0}}
