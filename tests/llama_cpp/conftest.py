"""The llama.cpp integration test needs a running server (tests/llama_cpp/run.sh starts one):
`pytest tests` does not collect it unless SPATIALNAV_LLAMA_URL is set. Naming the file on the
command line still collects it, and it then skips with the reason."""

import os

if not os.environ.get("SPATIALNAV_LLAMA_URL"):
    collect_ignore = ["test_llama_cpp.py"]
