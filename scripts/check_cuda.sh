#!/usr/bin/env bash
# Compiles the CUDA build (`--features cuda`) on a machine without a GPU or
# a system CUDA toolkit.
#
# The toolkit comes from the Python wheels NVIDIA publishes on the package
# registry (nvcc, its front end and NVVM, the runtime headers, CCCL), installed into
# target/cuda-toolkit, pinned below. candle's build scripts then compile its
# CUDA kernels to PTX with that nvcc, and cargo checks every crate against
# candle's CUDA backend. Nothing is linked or run: that needs a GPU driver.
#
# Usage: scripts/check_cuda.sh            (from the repository root)
# Env:   SSR_CUDA_TOOLKIT  an existing toolkit folder (with bin/nvcc) to use
#        CUDA_COMPUTE_CAP  the architecture the kernels target (default 80)
set -euo pipefail
cd "$(dirname "$0")/.."

# CUDA 13.4: the newest release candle's cudarc (0.19.10) knows.
CUDA_WHEELS=(
  nvidia-cuda-nvcc==13.4.92
  nvidia-cuda-crt==13.4.92
  nvidia-nvvm==13.4.92
  nvidia-cuda-runtime==13.4.92
  nvidia-cuda-cccl==13.3.5.0.6
)

toolkit="${SSR_CUDA_TOOLKIT:-}"
if [ -z "$toolkit" ]; then
  wheels="target/cuda-toolkit"
  toolkit="$wheels/nvidia/cu13"
  if [ ! -x "$toolkit/bin/nvcc" ]; then
    echo "installing nvcc and the CUDA headers from the package registry into $wheels"
    python3 -m pip install --quiet --disable-pip-version-check --no-warn-script-location \
      --target "$wheels" "${CUDA_WHEELS[@]}"
  fi
fi
if [ ! -x "$toolkit/bin/nvcc" ]; then
  echo "error: no nvcc at $toolkit/bin/nvcc" >&2
  exit 1
fi
toolkit="$(cd "$toolkit" && pwd)"

export CUDA_ROOT="$toolkit" CUDA_PATH="$toolkit" CUDA_HOME="$toolkit"
export PATH="$toolkit/bin:$PATH"
# The CUDA headers include CCCL's (<nv/target>, cub, thrust), which the
# wheels keep in a folder of their own.
if [ -d "$toolkit/include/cccl" ]; then
  export CPATH="$toolkit/include/cccl${CPATH:+:$CPATH}"
fi
export CUDA_COMPUTE_CAP="${CUDA_COMPUTE_CAP:-80}"
nvcc --version | tail -n 2

cargo check --release -p ssr --features cuda --lib --tests --examples
cargo check --release -p ssr-cli --features cuda
echo "CUDA build checked (compute capability $CUDA_COMPUTE_CAP, $(nvcc --version | grep -o 'release [0-9.]*'))"
