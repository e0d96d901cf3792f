# expect: unknown plugin 'toys/scale'
# expect: did you mean toy/scale
# line: 8
plugin_paths: [../toys/kf_toys]
stages:
  src: {uses: toy/source}
  scale:
    uses: toys/scale
    inputs: {x: src}
