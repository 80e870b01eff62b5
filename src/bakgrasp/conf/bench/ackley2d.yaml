# one benchmark: ackley2d
names: [ackley2d]
