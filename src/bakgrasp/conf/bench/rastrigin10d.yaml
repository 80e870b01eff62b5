# one benchmark: rastrigin10d
names: [rastrigin10d]
