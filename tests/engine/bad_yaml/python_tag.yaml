# expect: YAML error
# expect: could not determine a constructor for the tag
plugin_paths: [../toys/kf_toys]
stages:
  src:
    uses: toy/source
    params: {label: !!python/object/apply:os.system ["echo pwned"]}
