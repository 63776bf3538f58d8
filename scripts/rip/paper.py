"""The paper's numbers (Kamarudin et al., IJIE 16(5), 2024) and the project's scenario.

docs/model.md section 2 (Table 2), section 5 (designs) and section 6 (scenario). The
Table 3 and 4 values are copied from the paper's text as printed.
"""

# Table 2 (g = 9.8, no friction), with the FMU parameter names.
TABLE2 = {
    "m1": 0.056,
    "l1": 0.16,
    "c1": 0.08,
    "J1": 0.00215058,
    "m2": 0.022,
    "l2": 0.16,
    "c2": 0.08,
    "J2": 0.00018773,
    "Rm": 2.5604,
    "Kb": 0.01826,
    "Kt": 0.01826,
    "g": 9.8,
    "b1": 0.0,
    "b2": 0.0,
}
# The controller's design model: the subset of Table 2 that enters A and B.
DESIGN_MODEL = {k: TABLE2[k] for k in ("m2", "l1", "c2", "J1", "J2", "Rm", "Kb", "Kt", "g", "b1", "b2")}

X0 = (0.0, 0.1, 0.0, 0.0)  # docs/model.md section 6: pendulum 0.1 rad from upright, at rest
STOP_TIME = 10.0
SAMPLE_PERIOD = 1e-3
BAND = 0.002  # rad, settling band |y| <= BAND

FSF_POLES = (-2 + 1j, -2 - 1j, -5 + 3j, -5 - 3j)  # Section 3, Eq. 19
Q = {  # Eq. 21, R = 1
    "Q1": (1.0, 1.0, 1.0, 1.0),
    "Q2": (15.0, 1.0, 1.0, 1.0),
    "Q3": (100.0, 20.0, 10.0, 1.0),
}
R = 1.0

# The paper's printed gains (Eq. 19, 22-24), for the report.
PAPER_GAINS = {
    "FSF": (-1.1226, -56.5708, -1.2465, -7.0956),
    "LQR Q1": (-0.9906, -70.2929, -1.5998, -9.4630),
    "LQR Q2": (-3.8333, -87.4062, -3.0187, -11.8154),
    "LQR Q3": (-9.8672, -137.6378, -6.8427, -18.7247),
}

# Tables 3 and 4, a row per run in the order of PAPER_COLUMNS: {run: {(signal, metric): value}};
# signal theta2 = pendulum, theta1 = arm. Table 4's LQR column repeats Table 3's Q3 column.
PAPER_COLUMNS = (("theta2", "rise"), ("theta1", "rise"), ("theta2", "settling"), ("theta1", "settling"),
                 ("theta2", "peak"), ("theta1", "peak"))
PAPER_TABLE = {run: dict(zip(PAPER_COLUMNS, row, strict=True)) for run, row in {
    "FSF": (0.0971, 0.6637, 4.2110, 4.2110, 0.0264, 1.1860),
    "LQR Q1": (0.0751, 0.7509, 4.7510, 8.3510, 0.0208, 1.1490),
    "LQR Q2": (0.0313, 0.4525, 3.2630, 3.2630, 0.0161, 0.8448),
    "LQR Q3": (0.2230, 0.3507, 2.0800, 2.3530, 0.0799, 0.6595),
}.items()}


def scenarios():
    """The paper's four runs: (label, file stem, simulate() keyword arguments)."""
    common = {"x0": X0, "stop_time": STOP_TIME, "controller_parameters": {"sample_period": SAMPLE_PERIOD}}
    # q, r do not change the FSF gains; they set the weights of its cost output, so that
    # its cost is comparable with LQR Q3's.
    runs = [("FSF", "fsf", {"design": "pole_placement", "poles": FSF_POLES, "q": Q["Q3"], "r": R})]
    for name, q in Q.items():
        runs.append((f"LQR {name}", f"dlqr_{name.lower()}", {"design": "dlqr", "q": q, "r": R}))
    return [(label, stem, {**common, **kw}) for label, stem, kw in runs]


# The SSP's parameter set: Table 2, x0, and the dlqr Q3 design (poles kept for FSF).
def ssp_parameters():
    plant = dict(TABLE2)
    plant.update({f"{s}_0": v for s, v in zip(("theta1", "theta2", "omega1", "omega2"), X0)})
    controller = {"design": "dlqr"}
    controller.update({f"q{i}": v for i, v in enumerate(Q["Q3"], start=1)})
    controller["r"] = R
    controller["sample_period"] = SAMPLE_PERIOD
    for i, p in enumerate(FSF_POLES, start=1):
        controller[f"p{i}_re"], controller[f"p{i}_im"] = p.real, p.imag
    controller.update(DESIGN_MODEL)
    return {"plant": plant, "controller": controller}
