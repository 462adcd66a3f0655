# One palette for figures, Rerun recordings and the HTML report (the paper's colours).
# Hex sRGB strings; g2p.palette turns them into matplotlib colours or RGB(A) 0..255 for Rerun.
open: "#1f77b4"            # open loop: blue (paper figs. 3-10)
closed: "#ff7f0e"          # closed loop: orange
desired: "#000000"         # desired trajectory
ol_with_cl_map: "#2ca02c"  # switched maps (paper fig. 9): open loop with the CL-trained map, green
cl_with_ol_map: "#d62728"  # closed loop with the OL-trained map, red
published: "#7f7f7f"       # published values marked on figures
# The three muscles (tendons T0, T1, T2): clash with none of the four loop colours above.
muscles: ["#9467bd", "#17becf", "#8c564b"]   # purple, cyan, brown
