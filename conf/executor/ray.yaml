name: ray
address: null    # $RAY_ADDRESS wins; null and unset = start a local Ray
num_cpus: null
