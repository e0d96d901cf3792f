# expect: parameter 'tags': expected a list, got 'walking'
# line: 8
plugin_paths: [../toys/kf_toys]
stages:
  read:
    uses: toy/reader
    params:
      tags: walking
