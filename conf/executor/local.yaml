name: local
workers: null    # null = all cores; 1 = run inline
