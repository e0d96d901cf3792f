# expect: no 'stages:' mapping
name: nothing here
