#!/usr/bin/python3
"""Writes the bad-input corpus (tests/bad_inputs/*/...) and its MANIFEST.

The files are committed; this script documents how each was made and can rebuild them:
    /usr/bin/python3 tests/bad_inputs/make_corpus.py [BASE_RUN_FOLDER]
BASE_RUN_FOLDER (a finished 1-iteration vehicles run, hidden 4) is needed only for the
policy files cut from a real checkpoint; without it those files are left as they are.
The .pt files are made with Debian's python3-torch (torch.jit), which writes the same
TorchScript archive format that torch::save / torch::load use in C++.
"""
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
CONFIGS = os.path.join(HERE, "..", "..", "configs")
manifest = []


def put(rel, data, command, fragment):
    path = os.path.join(HERE, rel)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    if data is not None:
        with open(path, "wb") as f:
            f.write(data.encode() if isinstance(data, str) else data)
    manifest.append((rel, command, fragment))


# Deep nesting: 10,000 levels where the issue asks for it (nots, parentheses, minus signs),
# 1,000 for the other shapes, already four times the limit (kMaxSpecNesting = 256).
# --- specs: `stlgame stl --spec "$(cat FILE)" --trace GOOD.csv` (signals x, y) ----------
n = 10000
specs = [
    ("empty", "", "unexpected end of spec"),
    ("whitespace_only", "  \t  ", "unexpected end of spec"),
    ("deep_not_10000", "not " * n + "x > 0", "nesting deeper than 256 levels"),
    ("deep_bang_10000", "!" * n + "(x > 0)", "nesting deeper than 256 levels"),
    ("deep_parens_10000", "(" * n + "x > 0" + ")" * n, "nesting deeper than 256 levels"),
    ("deep_minus_10000", "x > " + "-" * n + "y", "nesting deeper than 256 levels"),
    ("deep_always_1000", "always[0,1] " * 1000 + "x > 0", "nesting deeper than 256 levels"),
    ("deep_exponent_10000", "x" + "^1" * n + " > 0", "nesting deeper than 256 levels"),
    ("deep_abs_1000", "abs(" * 1000 + "x" + ")" * 1000 + " > 0", "nesting deeper than 256 levels"),
    ("long_and_chain_1000", " and ".join(["x > 0"] * 1000), "nesting deeper than 256 levels"),
    ("long_implies_chain_1000", " -> ".join(["x > 0"] * 1000), "nesting deeper than 256 levels"),
    ("long_sum_1000", " + ".join(["x"] * 1000) + " > 0", "nesting deeper than 256 levels"),
    ("unclosed_parens_10000", "(" * n, "nesting deeper than 256 levels"),
    ("huge_interval_bound", "always[0,99999999999999999999](x > 0)", "is too large"),
    ("huge_interval_exponent", "always[0,1e20](x > 0)", "non-negative integer"),
    ("interval_reversed", "always[5,2](x > 0)", "exceeds upper bound"),
    ("interval_negative", "eventually[-1,2](x > 0)", "non-negative"),
    ("interval_inf_lower", "always[inf,2](x > 0)", "only the upper bound may be inf"),
    ("interval_fraction", "always[0,2.5](x > 0)", "non-negative integer"),
    ("interval_unclosed", "always[0,2(x > 0)", "expected ']'"),
    ("non_utf8_bytes", b"x > 0 and \xff\xfe y > 0", "invalid UTF-8 byte 0xff"),
    ("non_ascii_char", "x \u2265 0", "non-ASCII character"),
    ("control_char", "x > \x1b0", "control character 0x1b"),
    ("number_out_of_range", "x > 1e999", "out of the range of a double"),
    ("malformed_number", "x > 1.2.3", "malformed number"),
    ("chained_comparison", "0 < x < 1", "cannot be chained"),
    ("single_equals", "x = 0", "comparisons are >="),
    ("missing_rparen", "always[0,2](x > 0", "expected ')'"),
    ("extra_rparen", "x > 0)", "after the end of the formula"),
    ("unknown_function", "foo(x) > 0", "unknown function 'foo'"),
    ("reserved_word_signal", "always > 0", "reserved word"),
    ("expression_not_formula", "x + 1", "expected a formula"),
    ("formula_in_arithmetic", "x + (y > 0) > 1", "expected an arithmetic expression"),
    ("non_constant_exponent", "x ^ y > 0", "must be a constant number"),
    ("exponent_overflow", "x ^ 10 ^ 10 ^ 10 > 0", "not a finite number"),
    ("unknown_signal", "always(z > 0)", "signal 'z'"),
    ("trailing_garbage", "x > 0 y", "after the end of the formula"),
    ("newline_inside", "x >\n", "unexpected end of spec"),
    ("nan_robustness", "sqrt(-1 - x * x) > 0", "robustness is NaN"),
]
for name, text, frag in specs:
    put("spec/" + name + ".spec", text, "stl-spec", frag)

# --- CSV traces: `stlgame stl --spec "x > 0" --trace FILE` ------------------------------
csvs = [
    ("empty", "", "the file is empty"),
    ("blank_lines_only", "\n\n  \n", "the file is empty"),
    ("header_only", "x,y\n", "no sample rows"),
    ("ragged_row", "x,y\n1,2\n3\n", "row has 1 fields"),
    ("too_many_fields", "x,y\n1,2,3\n", "row has 3 fields"),
    ("non_numeric", "x,y\n1,abc\n", "is not a number"),
    ("empty_cell", "x,y\n1,\n", "is not a number"),
    ("nan_value", "x,y\nnan,1\n", "not finite"),
    ("inf_value", "x,y\n1,inf\n", "not finite"),
    ("neg_inf_value", "x,y\n-Infinity,1\n", "not finite"),
    ("overflow_value", "x,y\n1e999,1\n", "is not a number"),
    ("duplicate_header", "x,x\n1,2\n", "appears twice"),
    ("bad_header_name", "x,2y\n1,2\n", "is not a signal name"),
    ("empty_header_field", "x,,y\n1,2,3\n", "is not a signal name"),
    ("utf8_bom", "\ufeffx,y\n1,2\n", "is not a signal name"),
    ("non_utf8_header", b"x,\xff\xfe\n1,2\n", "\\xff"),
    ("non_utf8_value", b"x,y\n1,\xc3\x28\n", "is not a number"),
    ("nul_byte", b"x,y\n1,\x002\n", "is not a number"),
    ("truncated_number", "x,y\n0.5,1\n-0.25,2\n1,3e", "is not a number"),
    ("binary_garbage", bytes(range(256)) * 4, "is not a signal name"),
    ("missing_signal", "a,b\n1,2\n", "signal 'x'"),
]
for name, text, frag in csvs:
    put("csv/" + name + ".csv", text, "stl-trace", frag)

# --- scenarios: `stlgame fsp --scenario FILE --out OUT/run ...` -------------------------
with open(os.path.join(CONFIGS, "vehicles.yaml")) as f:
    vehicles = f.read()


def edit(old, new):
    assert old in vehicles, old
    return vehicles.replace(old, new, 1)


spec_line = vehicles[vehicles.index("spec: >"):]
scenarios = [
    ("empty", "", "the scenario file is empty"),
    ("comment_only", "# nothing here\n", "the scenario file is empty"),
    ("list_not_mapping", "- a\n- b\n", "must be a mapping"),
    ("yaml_syntax_error", "name: [vehicles\ngame: vehicles\n", "YAML syntax error"),
    ("tab_indent", "name: vehicles\n\tgame: vehicles\n", "YAML syntax error"),
    ("truncated_half", vehicles[: len(vehicles) // 2], "missing required key"),
    ("truncated_mid_token", vehicles[: vehicles.index("initial_conditions") + 9],
     "initial_conditions"),
    ("unknown_key", vehicles + "colour: blue\n", "unknown key 'colour'"),
    ("unknown_game", edit("game: vehicles", "game: tanks"), "unknown game 'tanks'"),
    ("missing_spec", vehicles[: vehicles.index("spec: >")], "missing required key 'spec'"),
    ("spec_syntax_error", vehicles[: vehicles.index("spec: >")] + "spec: always[0,49](ego_x > )\n",
     "spec syntax error"),
    ("spec_deep_nesting", vehicles[: vehicles.index("spec: >")] + "spec: " + "not " * n + "ego_x > 0\n",
     "nesting deeper than 256 levels"),
    ("spec_unknown_signal", edit("ego_x - opp_x", "ego_w - opp_x"), "unknown signal 'ego_w'"),
    ("spec_not_string", vehicles[: vehicles.index("spec: >")] + "spec: [a, b]\n", "'spec' must be a string"),
    ("dt_negative", edit("dt: 0.1 ", "dt: -0.1 "), "'dt' must be > 0"),
    ("dt_nan", edit("dt: 0.1 ", "dt: .nan "), "'dt' must be finite"),
    ("dt_inf", edit("dt: 0.1 ", "dt: .inf "), "'dt' must be finite"),
    ("dt_string", edit("dt: 0.1 ", "dt: fast "), "'dt' must be a number"),
    ("horizon_huge", edit("horizon: 50 ", "horizon: 1000000000000 "), "'horizon' must be between"),
    ("horizon_one", edit("horizon: 50 ", "horizon: 1 "), "'horizon' must be between"),
    ("horizon_fraction", edit("horizon: 50 ", "horizon: 2.5 "), "'horizon' must be an integer"),
    ("horizon_int_overflow", edit("horizon: 50 ", "horizon: 99999999999999999999999 "),
     "'horizon' must be an integer"),
    ("action_bounds_short", edit("low: [-3.2, -3.0]", "low: [-3.2]"), "'action_bounds.low' has 1 values"),
    ("action_bounds_reversed", edit("low: [-3.2, -3.0]", "low: [3.3, -3.0]"), "must be below high"),
    ("action_bounds_nan", edit("low: [-3.2, -3.0]", "low: [.nan, -3.0]"), "must be finite"),
    ("observation_scale_zero", edit("[1.0, 1.0, 0.42, 2.0, 3.14]", "[1.0, 0.0, 0.42, 2.0, 3.14]"),
     "'observation_scale' values must be > 0"),
    ("observation_scale_long", edit("[1.0, 1.0, 0.42, 2.0, 3.14]", "[1.0, 1.0, 0.42, 2.0, 3.14, 1]"),
     "'observation_scale' has 6 values"),
    ("init_state_short", edit("{ego: [-1.0, -1.0, 0, 0, 0]", "{ego: [-1.0, -1.0, 0, 0]"),
     "'initial_conditions[0].ego' has 4 values"),
    ("init_state_inf", edit("{ego: [-1.0, -1.0, 0, 0, 0]", "{ego: [-1.0, -.inf, 0, 0, 0]"),
     "must be finite"),
    ("init_empty", vehicles[: vehicles.index("initial_conditions:")] + "initial_conditions: []\n" + spec_line,
     "'initial_conditions' must be a non-empty list"),
    ("d_min_negative", edit("d_min: 0.2", "d_min: -1"), "'d_min' must be >= 0"),
    ("region_bad_type", edit("{type: circle,", "{type: hexagon,"), "must be 'box' or 'circle'"),
    ("region_radius_zero", edit("radius: 0.4", "radius: 0"), "must be > 0"),
    ("param_unknown_key", edit("  a_max: 9.51", "  a_max: 9.51\n  turbo: 1"), "unknown key 'params.turbo'"),
    ("param_negative_wheelbase", edit("wheelbase: 0.3302", "wheelbase: -0.3302"), "wheelbase"),
    ("complex_key", vehicles + "? [a, b]\n: 1\n", "not a plain name"),
    ("key_with_newline", '"col\\nour": blue\n' + vehicles, "unknown key 'col\\nour'"),
    ("region_complex_key", edit("  red_circle:", "  ? [red, circle]\n  :"), "not a plain name"),
    ("non_utf8_bytes", vehicles.encode().replace(b"name: vehicles", b"name: veh\xff\xfeicles"), "'name' is not valid UTF-8"),
    ("deep_yaml_nesting", "name: " + "[" * n + "]" * n + "\n", "YAML syntax error"),
]
for name, text, frag in scenarios:
    put("scenario/" + name + ".yaml", text, "fsp-scenario", frag)

# --- run folders: a file of a good run replaced, then `fsp --resume` / `exploit --run` ---
good_config = """scenario: configs/vehicles.yaml
init: 0
iterations: 1
br: grad
seed: 0
averaging: uniform
epochs: 2
lr: 0.001
restarts: 1
warm_start: false
train_semantics: lse
temperature: 10
opponent_samples: 0
hidden: 4
dtype: float32
parallel_brs: true
plot_samples: 0
"""


def cfg(old, new):
    assert old in good_config, old
    return good_config.replace(old, new, 1)


configs = [
    ("truncated", good_config[: len(good_config) // 2] + "hid", "unknown key 'warm_shid'"),
    ("truncated_in_a_list", good_config[: len(good_config) // 2] + "hidden: [4, ", "YAML syntax error"),
    ("not_mapping", "- 1\n- 2\n", "must be a mapping"),
    ("unknown_key", good_config + "colour: blue\n", "unknown key 'colour'"),
    ("lr_nan", cfg("lr: 0.001", "lr: .nan"), "'lr' must be finite"),
    ("lr_negative", cfg("lr: 0.001", "lr: -1"), "--lr must be > 0"),
    ("temperature_inf", cfg("temperature: 10", "temperature: .inf"), "'temperature' must be finite"),
    ("epochs_zero", cfg("epochs: 2", "epochs: 0"), "--epochs must be >= 1"),
    ("epochs_string", cfg("epochs: 2", "epochs: many"), "'epochs' must be an integer"),
    ("dtype_float16", cfg("dtype: float32", "dtype: float16"), "--dtype must be float32 or float64"),
    ("br_unknown", cfg("br: grad", "br: magic"), "'magic'"),
    ("warm_start_not_bool", cfg("warm_start: false", "warm_start: maybe"), "must be true or false"),
    ("seed_negative", cfg("seed: 0", "seed: -5"), "'seed' must be >= 0"),
    ("non_utf8", good_config.encode().replace(b"br: grad", b"br: gr\xffad"), "'br' is not valid UTF-8"),
]
for name, text, frag in configs:
    put("run_config/" + name + ".yaml", text, "run-config", frag)

states = [
    ("empty", "", "is not a valid run state"),
    ("truncated", '{"ego_weights": [0.5, 0.5], "opp_weights": [0.5,', "is not a valid run state"),
    ("wrong_types", '{"ego_weights": "half", "opp_weights": [1], "history": []}\n', "is not a valid run state"),
    ("weights_mismatch", '{"ego_weights": [1, 0, 0], "opp_weights": [1], "history": []}\n', "is inconsistent"),
    ("nan_literal", '{"ego_weights": [NaN], "opp_weights": [1], "history": []}\n', "is not a valid run state"),
    ("non_utf8", b'{"ego_weights": [1], "opp_weights": [1], "history": [], "\xff": 1}\n', "is not a valid run state"),
]
for name, text, frag in states:
    put("run_state/" + name + ".json", text, "run-state", frag)

# --- policy checkpoints: RUN/policies/ego_001.pt replaced, then exploit / resume ---------
put("policy/empty.pt", b"", "run-policy", "cannot read policy checkpoint")
put("policy/text_file.pt", "this is not a checkpoint\n", "run-policy", "cannot read policy checkpoint")
put("policy/random_bytes.pt", bytes((i * 7919 + 13) % 256 for i in range(4096)), "run-policy",
    "cannot read policy checkpoint")
put("policy/zip_header_only.pt", b"PK\x03\x04" + b"\x00" * 60, "run-policy", "cannot read policy checkpoint")

base = sys.argv[1] if len(sys.argv) > 1 else None
if base:
    with open(os.path.join(base, "policies", "ego_001.pt"), "rb") as f:
        good = f.read()
    put("policy/truncated_half.pt", good[: len(good) // 2], "run-policy", "cannot read policy checkpoint")
    put("policy/truncated_tail.pt", good[:-100], "run-policy", "cannot read policy checkpoint")
    # A flipped byte in the zip signature; one inside the tensor data is not detected,
    # since torch::load does not verify the archive's CRCs (docs/reliability.md).
    put("policy/bitflip_signature.pt", bytes([good[0] ^ 0xFF]) + good[1:], "run-policy",
        "cannot read policy checkpoint")
else:
    for name in ["truncated_half", "truncated_tail", "bitflip_signature"]:
        put("policy/" + name + ".pt", None, "run-policy", "cannot read policy checkpoint")

import torch  # noqa: E402


class Tensors(torch.nn.Module):
    """A module whose parameters "0".."k-1" are what torch::load(std::vector<Tensor>) reads."""

    def __init__(self, tensors):
        super().__init__()
        for i, t in enumerate(tensors):
            self.register_parameter(str(i), torch.nn.Parameter(t, requires_grad=False))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x


def save_tensors(rel, tensors, fragment):
    path = os.path.join(HERE, rel)
    torch.jit.save(torch.jit.script(Tensors(tensors)), path)
    manifest.append((rel, "run-policy", fragment))


H, obs, m = 4, 10, 2  # the base run: vehicles (n = 5), hidden 4
z = torch.zeros
save_tensors("policy/wrong_rank.pt", [z(16, 14), z(1, 16), z(1, 2, 4), z(1, 2)], "does not hold an LSTM stack")
save_tensors("policy/three_tensors.pt", [z(1, 16, 14), z(1, 16), z(1, 2, 4)], "does not hold an LSTM stack")
save_tensors("policy/wrong_obs_dim.pt", [z(1, 16, 11), z(1, 16), z(1, 2, 4), z(1, 2)], "does not match this run")
save_tensors("policy/wrong_hidden.pt", [z(1, 32, 18), z(1, 32), z(1, 2, 8), z(1, 2)], "does not match this run")
save_tensors("policy/wrong_action_dim.pt", [z(1, 16, 14), z(1, 16), z(1, 3, 4), z(1, 3)], "does not match this run")
save_tensors("policy/two_components.pt", [z(2, 16, 14), z(2, 16), z(2, 2, 4), z(2, 2)], "does not match this run")
nan = torch.full((1, 16, 14), float("nan"))
save_tensors("policy/nan_weights.pt", [nan, z(1, 16), z(1, 2, 4), z(1, 2)], "non-finite")
inf = torch.full((1, 2), float("inf"))
save_tensors("policy/inf_bias.pt", [z(1, 16, 14), z(1, 16), z(1, 2, 4), inf], "non-finite")


class Doubler(torch.nn.Module):
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return 2 * x


# A TorchScript policy of the wrong interface: a trivial scripted module, no LSTM stack.
# Also read as a run's checkpoint (run-policy), where it must be refused the same way.
path = os.path.join(HERE, "policy", "torchscript_wrong_interface.pt")
torch.jit.save(torch.jit.script(Doubler()), path)
manifest.append(("policy/torchscript_wrong_interface.pt", "run-policy", "does not hold an LSTM stack"))

# --- TorchScript policy files: `stlgame eval --scenario vehicles --ego FILE --opp RUN:avg`
from typing import Tuple  # noqa: E402


class Policy(torch.nn.Module):
    """The policy-file interface (docs/torchscript.md), with one thing wrong per file."""

    def __init__(self, version=1, obs_dim=10, action_dim=2, weights=(1.0,), role="ego", mode=0):
        super().__init__()
        self.interface_version = version
        self.num_policies = len(weights)
        self.obs_dim = obs_dim
        self.action_dim = action_dim
        self.weights = torch.tensor(weights, dtype=torch.float64)
        self.scenario = "vehicles"
        self.role = role
        self.dt = 0.1
        self.action_low = torch.tensor([-3.2, -3.0], dtype=torch.float64)
        self.action_high = torch.tensor([3.2, 3.0], dtype=torch.float64)
        self.mode = mode

    @torch.jit.export
    def initial_state(self, batch: int) -> Tuple[torch.Tensor, torch.Tensor]:
        return torch.zeros(batch, 4), torch.zeros(batch, 4)

    @torch.jit.export
    def step(self, k: int, obs: torch.Tensor, h: torch.Tensor,
             c: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        if self.mode == 1:
            raise RuntimeError("this policy always fails")
        if self.mode == 2:
            return torch.zeros(obs.size(0), 3), h, c
        if self.mode == 3:
            return torch.full((obs.size(0), 2), float("nan")), h, c
        return torch.zeros(obs.size(0), 2), h, c

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x


class WrongStep(torch.nn.Module):
    @torch.jit.export
    def initial_state(self, batch: int) -> Tuple[torch.Tensor, torch.Tensor]:
        return torch.zeros(batch, 4), torch.zeros(batch, 4)

    @torch.jit.export
    def step(self, obs: torch.Tensor) -> torch.Tensor:
        return obs

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x


def script(rel, module, fragment):
    path = os.path.join(HERE, rel)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    torch.jit.save(torch.jit.script(module), path)
    manifest.append((rel, "eval-policy", fragment))


script("torchscript/wrong_interface.pt", Doubler(), "does not implement the stlgame policy interface")
script("torchscript/wrong_step_signature.pt", WrongStep(), "has the signature")
script("torchscript/interface_version_99.pt", Policy(version=99), "interface_version 99")
script("torchscript/weights_not_normalised.pt", Policy(weights=(0.3, 0.3)), "not 1")
script("torchscript/wrong_obs_dim.pt", Policy(obs_dim=7), "has obs_dim 7")
script("torchscript/wrong_role.pt", Policy(role="referee"), "not ego or opp")
script("torchscript/step_raises.pt", Policy(mode=1), "step() failed")
script("torchscript/step_wrong_shape.pt", Policy(mode=2), "step returned an action of shape")
script("torchscript/nan_actions.pt", Policy(mode=3), "non-finite")
put("torchscript/text_file.pt", "def step(self): pass\n", "eval-policy", "is not a TorchScript file")
put("torchscript/empty.pt", b"", "eval-policy", "is not a TorchScript file")
# A plain torch.save (pickle) file: not a TorchScript archive at all.
path = os.path.join(HERE, "policy", "python_pickle.pt")
torch.save([z(1, 16, 14), z(1, 16), z(1, 2, 4), z(1, 2)], path)
manifest.append(("policy/python_pickle.pt", "run-policy", "cannot read policy checkpoint"))

with open(os.path.join(HERE, "MANIFEST"), "w") as f:
    f.write("# Bad-input corpus: FILE COMMAND EXPECTED-FRAGMENT-OF-THE-ERROR-LINE\n")
    f.write("# Written by make_corpus.py; run by tests/bad_inputs_test.sh, which documents the commands.\n")
    for rel, command, fragment in manifest:
        f.write(f"{rel}\t{command}\t{fragment}\n")
print(len(manifest), "files")
