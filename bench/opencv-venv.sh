# Sourced by the benchmark scripts: a virtual environment with OpenCV for the baselines, made
# on first use (PyPI). Sets $venv.
venv=target/bench-venv
if ! "$venv/bin/python" -c "import cv2" 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q opencv-python-headless
fi
