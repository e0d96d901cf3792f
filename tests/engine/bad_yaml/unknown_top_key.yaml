# expect: unknown top-level key 'stage'
# expect: did you mean 'stages'?
# line: 5
plugin_paths: [../toys/kf_toys]
stage:
  src: {uses: toy/source}
