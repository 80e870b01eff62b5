# one benchmark: ackley2d_far
names: [ackley2d_far]
