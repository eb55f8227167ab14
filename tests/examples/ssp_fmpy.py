import argparse

import numpy as np
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

cli = argparse.ArgumentParser()
cli.add_argument("ssp", nargs="?", default="dist/identify.ssp")
cli.add_argument("csv", nargs="?", help="write every connector at every step here")
cli.add_argument("--no-parameter-set", action="store_true",
                 help="run as simulate_ssp does when given none: the FMUs' own start values")
args = cli.parse_args()

ssd = read_ssd(args.ssp, validate=True)  # checks SystemStructure.ssd against the SSP 1.0 schema

# simulate_ssp applies only the parameter set it is given, with names "component.variable":
# collect the components' bindings (resources/*.ssv) into one.
parameters = ParameterSet(name=ssd.name)
for component in ssd.system.elements:
    for binding in component.parameterBindings:
        for values in binding.parameterValues:
            for p in values.parameters:
                parameters.parameters.append(Parameter(name=f"{component.name}.{p.name}", type=p.type, value=p.value))

result = simulate_ssp(args.ssp, stop_time=60.0, step_size=1e-3,
                      parameter_set=None if args.no_parameter_set else parameters)

# Each row holds the connector values after the step that starts at its "time". fmpy's summed
# time falls short of the stop time by 5e-11 s, so it takes one step more, from 60 s: the
# values at t = 60 s are those of the row before.
print("rows", len(result), "last step from", result["time"][-1])
print("at t = 60 s (after the step from", result["time"][-2], "s):")
for name in ["gamma1_hat", "gamma2_hat", "b_hat", "gamma1_ls", "gamma2_ls", "b_ls"]:
    print(f"{name:10s} {result['ident.' + name][-2]:.17g}")
if args.csv:
    np.savetxt(args.csv, np.array(result.tolist()), delimiter=",", fmt="%.17g",
               header=",".join(result.dtype.names), comments="")
