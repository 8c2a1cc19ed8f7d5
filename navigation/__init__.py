"""Pure navigation algorithms (no transport): gradient planner, vicinity gradient, fuzzy
controllers, VFF and the run figure. Units: metres, radians, seconds; grids are indexed
[row, col] with row 0 at the bottom (y = origin_y)."""
