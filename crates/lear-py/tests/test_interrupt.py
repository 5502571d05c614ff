"""Long calls release the GIL and stop at Ctrl-C, leaving no file under a final name."""

import signal
import subprocess
import sys
import threading
import time

import lear

SIMULATE = """
import lear, sys
print("started", flush=True)
lear.simulate(sys.argv[1], preset="forest", seconds=60.0, width=96, height=64, seed=1)
"""


def test_ctrl_c_stops_simulate_and_leaves_no_final_file(tmp_path):
    child = subprocess.Popen([sys.executable, "-c", SIMULATE, str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "started"
    time.sleep(2.0)
    child.send_signal(signal.SIGINT)
    _, err = child.communicate(timeout=60)
    assert child.returncode != 0
    assert "KeyboardInterrupt" in err, err
    names = [p.name for p in tmp_path.iterdir()]
    assert not any(n.endswith(("_data.h5", "_pose_gt.h5", "_global.pcd")) for n in names), names


def test_simulate_releases_the_gil(tmp_path):
    ticks = 0
    done = threading.Event()

    def work():
        lear.simulate(tmp_path, preset="indoor", seconds=0.5, width=96, height=64, seed=2)
        done.set()

    thread = threading.Thread(target=work)
    thread.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    thread.join()
    assert ticks > 50
