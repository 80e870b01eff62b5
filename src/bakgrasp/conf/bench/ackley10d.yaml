# one benchmark: ackley10d
names: [ackley10d]
