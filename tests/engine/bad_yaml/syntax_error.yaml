# expect: YAML syntax error
# line: 6
plugin_paths: [../toys/kf_toys]
stages:
  src: {uses: toy/source
  scale: {uses: toy/scale}
