"""Simulate a cell, measure it with noise, and estimate SOC with an interval."""

import socbounds as sb

cell = sb.CellParameters.perez2015()
truth = sb.simulate(cell, sb.Profile.pulse(cell.Q_nom), soc0=0.6)  # the "true" cell
measurement = truth.measure(noise_std=2e-3, seed=0)  # what a cycler would log

est = sb.estimate(cell, measurement, soc0=0.3, bounds=sb.Bounds.paper(), mode="hull")
k = -1
print(f"true SOC {truth.soc[k]:.3f}; estimate {est.soc[k]:.3f} "
      f"in [{est.soc_lower[k]:.3f}, {est.soc_upper[k]:.3f}]")
print(f"cell SOC {100 * est.cell_soc[k]:.1f} % "
      f"in [{100 * est.cell_soc_lower[k]:.1f}, {100 * est.cell_soc_upper[k]:.1f}] %")
print("most to least sensitive:", " > ".join(est.ranking().index))
est.to_frame().to_csv("estimate.csv", index=False)
