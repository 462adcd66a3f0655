# Posture: 1 s flexed, then 6 s standing straight (shared/spec/experiments.md, "Posture").
phases:
  - {duration: 1.0, angles: [1.0471975511965976, -1.5707963267948966]}
  - {duration: 6.0, angles: [0.0, 0.0]}
