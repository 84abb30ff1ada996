# Actuate as one container per service, from one image (docker/Dockerfile). The training
# service is the one writer of the store on the data volume; the policy service reads it.
# `docker compose config` validates this file (this repo's CI machine has no engine).
x-actuate: &actuate
  image: actuate:latest
  build:
    context: .
    dockerfile: docker/Dockerfile
  restart: unless-stopped
  environment:
    RAYON_NUM_THREADS: "1"

services:
  training:
    <<: *actuate
    command: ["serve", "training", "--listen", "0.0.0.0:50053", "--data", "/data", "--scenarios", "/opt/actuate/configs"]
    volumes:
      - actuate-data:/data
    healthcheck:
      test: ["CMD", "actuate", "health", "http://127.0.0.1:50053"]
      interval: 10s
      timeout: 6s
      retries: 3

  policy:
    <<: *actuate
    command: ["serve", "policy", "--listen", "0.0.0.0:50052", "--data", "/data"]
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
    command: ["serve", "simulation", "--listen", "0.0.0.0:50051", "--scenarios", "/opt/actuate/configs", "--policy", "http://policy:50052"]
    healthcheck:
      test: ["CMD", "actuate", "health", "http://127.0.0.1:50051"]
      interval: 10s
      timeout: 6s
      retries: 3

  vision:
    <<: *actuate
    command: ["serve", "vision", "--listen", "0.0.0.0:50054", "--scenarios", "/opt/actuate/configs"]
    healthcheck:
      test: ["CMD", "actuate", "health", "http://127.0.0.1:50054"]
      interval: 10s
      timeout: 6s
      retries: 3

  gateway:
    <<: *actuate
    command: ["serve", "gateway", "--listen", "0.0.0.0:8080",
              "--simulation", "http://simulation:50051", "--policy", "http://policy:50052",
              "--training", "http://training:50053", "--vision", "http://vision:50054"]
    environment:
      RAYON_NUM_THREADS: "1"
      # Set it in the shell or an .env file; the gateway refuses mutating calls without it.
      ACTUATE_TOKEN: ${ACTUATE_TOKEN:?set ACTUATE_TOKEN to the API token}
    ports:
      - "8080:8080"
    depends_on:
      - simulation
      - policy
      - training
      - vision
    healthcheck:
      test: ["CMD", "actuate", "health", "--http", "http://127.0.0.1:8080"]
      interval: 10s
      timeout: 6s
      retries: 3

volumes:
  actuate-data:
