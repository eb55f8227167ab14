from fmpy import simulate_fmu

# The plant on its own: the pendulum released from 0.5 rad with no voltage applied,
# over the default experiment (0 to 60 s). fmpy keeps at most 1000 output samples by
# default (here: a communication step of 64 ms); output_interval asks for the FMU's 1 ms.
result = simulate_fmu("dist/ServoPlant.fmu", start_values={"x0": 0.5},
                      output=["x", "x_true", "v_true"], output_interval=1e-3)

print("samples", len(result))
print("t_end  ", result["time"][-1])
print("x_true ", result["x_true"][0], "->", result["x_true"][-1])
print("x      ", result["x"][0], "(quantized by the encoder)")
