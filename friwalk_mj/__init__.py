"""friwalk-mj: a passive walker guided by braking its rear wheels, simulated in MuJoCo."""
