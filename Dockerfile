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

RUN groupadd --system --gid 10001 nearlimits \
    && useradd --system --uid 10001 --gid nearlimits --home-dir /home/nearlimits --create-home nearlimits \
    && mkdir -p /data /opt/nearlimits/jax-cache \
    && chown nearlimits:nearlimits /data /opt/nearlimits/jax-cache

WORKDIR /src
COPY pyproject.toml README.md ./
COPY nearlimits ./nearlimits
COPY core ./core
COPY server ./server
COPY web ./web
COPY static ./static
RUN pip install --no-cache-dir . && rm -rf /src

WORKDIR /home/nearlimits
USER 10001:10001

# Warm the JAX compilation cache for the dashboard's default envelope (the first request then
# skips most of the XLA compile); harmless if the cache is not used on this JAX version.
RUN python -c "from nearlimits.core import preset; from nearlimits.core.envelope import sample_envelope; sample_envelope(preset('berline'), 20.0, n_samples=1024, seed=0)"

EXPOSE 8000
VOLUME ["/data"]
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import urllib.request, sys; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=4).status == 200 else 1)"]

CMD ["nearlimits", "serve"]
