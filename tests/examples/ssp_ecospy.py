import argparse
from pathlib import Path

from ecospy import EcosSimulation, SimulationListener

cli = argparse.ArgumentParser()
cli.add_argument("ssp", nargs="?", default="dist/identify.ssp")
cli.add_argument("csv", nargs="?", help="write the recorded variables at every step here")
cli.add_argument("--no-parameter-set", action="store_true",
                 help="initialize without a parameter set: the FMUs' own start values")
args = cli.parse_args()

experiment = Path(args.ssp).stem  # servo-harness names the parameter set after the experiment
recorded = ["plant::x", "plant::x_true", "plant::v_true", "ident::u",
            "ident::gamma1_hat", "ident::gamma2_hat", "ident::b_hat",
            "ident::gamma1_ls", "ident::gamma2_ls", "ident::b_ls"]
rows = []

with EcosSimulation(ssp_path=args.ssp, step_size=1e-3) as sim:

    class Recorder(SimulationListener):
        def post(self, info):
            rows.append([sim.get_time()] + [sim.get_real(name) for name in recorded])

    sim.add_listener("recorder", Recorder())
    if args.no_parameter_set:
        sim.init()
    else:
        sim.init(parameter_set=experiment)  # applies resources/*.ssv
    Recorder().post(None)               # the start point
    sim.step(60_000)                    # 60 s at 1 ms
    print("steps", len(rows) - 1, "t_end", sim.get_time())
    for name in ["gamma1_hat", "gamma2_hat", "b_hat", "gamma1_ls", "gamma2_ls", "b_ls"]:
        print(f"{name:10s} {sim.get_real('ident::' + name):.17g}")
    sim.terminate()

if args.csv:
    with open(args.csv, "w") as f:
        f.write(",".join(["time"] + [n.replace("::", ".") for n in recorded]) + "\n")
        for row in rows:
            f.write(",".join(repr(v) for v in row) + "\n")
