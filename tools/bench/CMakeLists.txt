# Benchmarks are added here as the stages land.
