# Learns the easy MT10 tasks in tens of thousands of steps on a CPU (docs/configuration.md).
