"""Live estimation: feed samples one at a time, as they arrive from a BMS or cycler."""

import socbounds as sb

cell = sb.CellParameters.perez2015()
telemetry = sb.simulate(cell, sb.Profile.pulse(cell.Q_nom), soc0=0.6).measure()

observer = sb.IntervalObserver(cell, soc0=0.3)
previous = None
for t, current, voltage in zip(telemetry.time, telemetry.current, telemetry.voltage,
                               strict=True):
    out = observer.update(current, voltage, dt=None if previous is None else t - previous)
    previous = t
    if int(t) % 300 == 0:
        print(f"t = {t:6.0f} s  SOC {out.soc:.3f} in [{out.soc_lower:.3f}, {out.soc_upper:.3f}]"
              f"  flags {out.flags!r}")
