# nearlimits dashboard: REST API (/docs), landing page (/) and viser 3D views (/viewer/) on one port.
#   docker build -t nearlimits .
#   docker run --rm -p 8000:8000 nearlimits
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    NEARLIMITS_HOST=0.0.0.0 \
    NEARLIMITS_PORT=8000 \
    NEARLIMITS_DATA_DIR=/data \
    JAX_PLATFORMS=cpu \
    JAX_COMPILATION_CACHE_DIR=/opt/nearlimits/jax-cache \
    JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=0

# A C compiler for the planners' generated NLP code (core/planners/_codegen.py: about 2x faster
# solves; without one they fall back to CasADi's virtual machine). Debian's own versions of the
# suite the base image tracks are the tested ones, so they are not pinned here.
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends gcc libc6-dev \
    && rm -rf /var/lib/apt/lists/*

RUN groupadd --system --gid 10001 nearlimits \
    && useradd --system --uid 10001 --gid nearlimits --home-dir /home/nearlimits --create-home nearlimits \
    && mkdir -p /data /opt/nearlimits/jax-cache \
    && chown nearlimits:nearlimits /data /opt/nearlimits/jax-cache

WORKDIR /src
COPY pyproject.toml README.md ./
COPY nearlimits ./nearlimits
COPY core ./core
COPY storage ./storage
COPY services ./services
COPY server ./server
COPY web ./web
COPY static ./static
RUN pip install --no-cache-dir . && rm -rf /src

WORKDIR /home/nearlimits
USER 10001:10001

# Warm the JAX compilation cache for the dashboard's first chunk (2000 samples; the first request then
# skips most of the XLA compile; harmless if the cache is not used on this JAX version), and
# compile and cache (~/.cache/nearlimits) the two planners' obstacle-free NLPs, so that the first
# drive request does not pay ~20 s of C compilation.
RUN python -c "from nearlimits.core import preset; from nearlimits.core.envelope import sample_envelope; sample_envelope(preset('berline'), 20.0, n_samples=2000, seed=0)" \
    && python -c "from nearlimits.core.planners import make_planner; from nearlimits.storage import load_track; track = load_track(None); [make_planner(name, track) for name in ('2di', 'kinematic')]"

EXPOSE 8000
VOLUME ["/data"]
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import urllib.request, sys; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=4).status == 200 else 1)"]

CMD ["nearlimits", "serve"]
