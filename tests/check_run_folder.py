#!/usr/bin/python3
"""Checks that every file of an FSP run folder is complete: used after each SIGKILL by
tests/fsp_resume_test.sh and by tests/run_folder_faults_test.sh.

    /usr/bin/python3 tests/check_run_folder.py RUN [--no-tmp]

*.json must parse, *.yaml must parse to a mapping, *.csv must end with a newline and have
as many fields in every row as in its header, policies/*.pt must load as a TorchScript
archive holding the four tensors of an LSTM stack. Atomic writes go through NAME.tmp and
a rename, so a kill may leave a NAME.tmp behind: it is not a run file and is ignored,
unless --no-tmp (a finished run must have none). Prints one line; exit 1 on a problem.
"""
import json
import os
import sys

import torch
import yaml


def main():
    run = sys.argv[1]
    no_tmp = "--no-tmp" in sys.argv[2:]
    checked, tmp = 0, []
    for root, _, names in os.walk(run):
        for name in sorted(names):
            path = os.path.join(root, name)
            rel = os.path.relpath(path, run)
            if name.endswith(".tmp"):
                tmp.append(rel)
                continue
            try:
                if name.endswith(".json"):
                    with open(path) as f:
                        json.load(f)
                elif name.endswith(".yaml"):
                    with open(path) as f:
                        assert isinstance(yaml.safe_load(f), dict), "not a mapping"
                elif name.endswith(".csv"):
                    with open(path, "rb") as f:
                        data = f.read()
                    assert data.endswith(b"\n"), "does not end with a whole line"
                    lines = data.decode().splitlines()
                    width = lines[0].count(",")
                    bad = [i + 1 for i, l in enumerate(lines) if l.count(",") != width]
                    assert not bad, f"lines {bad[:3]} have a different number of fields"
                elif name.endswith(".pt"):
                    m = torch.jit.load(path)
                    params = dict(m.named_parameters())
                    assert sorted(params) == ["0", "1", "2", "3"], f"holds {sorted(params)}"
                    assert params["0"].dim() == 3 and params["2"].dim() == 3, "wrong ranks"
                elif name.endswith(".png"):
                    with open(path, "rb") as f:
                        assert f.read(8) == b"\x89PNG\r\n\x1a\n", "not a PNG"
                else:
                    raise AssertionError("unexpected file in a run folder")
            except Exception as e:  # noqa: BLE001 -- any failure is an incomplete file
                print(f"FAIL: {rel} is incomplete or corrupt: {type(e).__name__}: {e}")
                return 1
            checked += 1
    if no_tmp and tmp:
        print(f"FAIL: leftover temporary files in a finished run: {tmp}")
        return 1
    print(f"ok: {checked} files complete" + (f" ({len(tmp)} leftover .tmp ignored)" if tmp else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
