# expect: plugin path 'no/such/folder' does not exist
# line: 3
plugin_paths: [../toys/kf_toys, no/such/folder]
stages:
  src: {uses: toy/source}
