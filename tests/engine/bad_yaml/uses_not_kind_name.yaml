# expect: 'uses: source' is not KIND/NAME
# line: 6
plugin_paths: [../toys/kf_toys]
stages:
  src:
    uses: source
