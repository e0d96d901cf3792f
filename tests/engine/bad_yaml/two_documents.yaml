# expect: more than one YAML document
plugin_paths: [../toys/kf_toys]
stages:
  src: {uses: toy/source}
---
stages: {}
