# CPU-only image of traffic-rules. The service issue makes `serve` its entry point;
# for now the image validates the shipped scenario sets.
FROM python:3.11-slim
RUN useradd --create-home app
WORKDIR /app
COPY pyproject.toml README.md ./
COPY sim sim
COPY model model
COPY server server
COPY scenarios scenarios
RUN pip install --no-cache-dir --index-url https://download.pytorch.org/whl/cpu torch==2.13.0 \
 && pip install --no-cache-dir .
USER app
ENTRYPOINT ["traffic-rules"]
CMD ["validate", "--summary", "scenarios/il_train", "scenarios/rl_train", "scenarios/test"]
