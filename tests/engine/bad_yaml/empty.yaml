# expect: the pipeline file is empty
