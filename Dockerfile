# CPU-only image of traffic-rules running the service as a non-root user with the shipped models.
FROM python:3.11-slim
RUN useradd --create-home app
WORKDIR /app
COPY pyproject.toml README.md ./
COPY sim sim
COPY model model
COPY server server
COPY web_assets web_assets
COPY scenarios scenarios
COPY models models
RUN pip install --no-cache-dir --index-url https://download.pytorch.org/whl/cpu torch==2.13.0 \
 && pip install --no-cache-dir .
USER app
ENV TRAFFIC_RULES_DATA_DIR=/home/app/data
# The compiled simulation kernels (listed in sim/warmup.py) are cached where the serving user can
# write and compiled once here, so a container starts without the ~30 s first compilation.
ENV NUMBA_CACHE_DIR=/home/app/.cache/numba
RUN python -m sim.warmup
EXPOSE 8000
ENTRYPOINT ["traffic-rules"]
CMD ["serve", "--host", "0.0.0.0", "--port", "8000"]
