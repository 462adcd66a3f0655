# Closed-loop PI law on joint angles (equations 2-6), gains per (hip, knee).
P: [10.0, 15.0]
I: [2.0, 6.0]
delay: 0               # sensory delay, physics steps
