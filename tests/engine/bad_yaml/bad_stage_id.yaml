# expect: stage id '../evil' is not allowed
# line: 6
plugin_paths: [../toys/kf_toys]
stages:
  src: {uses: toy/source}
  ../evil: {uses: toy/source}
