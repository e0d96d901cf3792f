# expect: unknown plugin 'toy/sorce'
# expect: did you mean toy/source
# line: 6
plugin_paths: [../toys/kf_toys]
stages:
  src: {uses: toy/sorce}
