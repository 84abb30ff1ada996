# Actuate as one container per service, from one image (docker/Dockerfile). The training
# service is the one writer of the store on the data volume; the policy service reads it.
# Logs are JSON lines (one object each, with its spans' request_id / run_id); every service
# serves its Prometheus metrics at :9100/metrics, the gateway at :8080/metrics.
# `docker compose config` validates this file (this repo's CI machine has no engine).
x-actuate: &actuate
  image: actuate:latest
  build:
    context: .
    dockerfile: docker/Dockerfile
  restart: unless-stopped
  environment:
    RAYON_NUM_THREADS: "1"
    RUST_LOG: info

services:
  training:
    <<: *actuate
    command: ["--log-format", "json", "serve", "training", "--metrics-listen", "0.0.0.0:9100", "--listen", "0.0.0.0:50053", "--data", "/data", "--scenarios", "/opt/actuate/configs"]
    volumes:
      - actuate-data:/data
    healthcheck:
      test: ["CMD", "actuate", "health", "http://127.0.0.1:50053"]
      interval: 10s
      timeout: 6s
      retries: 3

  policy:
    <<: *actuate
    command: ["--log-format", "json", "serve", "policy", "--metrics-listen", "0.0.0.0:9100", "--listen", "0.0.0.0:50052", "--data", "/data"]
    volumes:
      - actuate-data:/data
    depends_on:
      training:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "actuate", "health", "http://127.0.0.1:50052"]
      interval: 10s
      timeout: 6s
      retries: 3

  simulation:
    <<: *actuate
    command: ["--log-format", "json", "serve", "simulation", "--metrics-listen", "0.0.0.0:9100", "--listen", "0.0.0.0:50051", "--scenarios", "/opt/actuate/configs", "--policy", "http://policy:50052"]
    healthcheck:
      test: ["CMD", "actuate", "health", "http://127.0.0.1:50051"]
      interval: 10s
      timeout: 6s
      retries: 3

  vision:
    <<: *actuate
    command: ["--log-format", "json", "serve", "vision", "--metrics-listen", "0.0.0.0:9100", "--listen", "0.0.0.0:50054", "--scenarios", "/opt/actuate/configs"]
    healthcheck:
      test: ["CMD", "actuate", "health", "http://127.0.0.1:50054"]
      interval: 10s
      timeout: 6s
      retries: 3

  gateway:
    <<: *actuate
    command: ["--log-format", "json", "serve", "gateway", "--listen", "0.0.0.0:8080",
              "--simulation", "http://simulation:50051", "--policy", "http://policy:50052",
              "--training", "http://training:50053", "--vision", "http://vision:50054"]
    environment:
      RAYON_NUM_THREADS: "1"
      RUST_LOG: info
      # Set it in the shell or an .env file; the gateway refuses mutating calls without it.
      ACTUATE_TOKEN: ${ACTUATE_TOKEN:?set ACTUATE_TOKEN to the API token}
    ports:
      - "8080:8080"
    depends_on:
      - simulation
      - policy
      - training
      - vision
    # Healthy once it and the four services behind it answer (/readyz).
    healthcheck:
      test: ["CMD", "actuate", "health", "--http", "--ready", "http://127.0.0.1:8080"]
      interval: 10s
      timeout: 6s
      retries: 3

volumes:
  actuate-data:
