name: local
workers: null    # null = all cores; 1 = run inline
recycle: 16      # a worker is replaced after this many units: bounds memory a unit leaves behind
