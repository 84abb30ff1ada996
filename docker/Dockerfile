# One image for every Actuate service: the `actuate` binary and the scenario files.
# Build: docker build -f docker/Dockerfile -t actuate .
FROM rust:1.88-bookworm AS build
WORKDIR /src
COPY . .
# Node.js and npm bundle the dashboard's browser code (crates/dashboard/build.rs); the
# store's queries are checked against the committed .sqlx/ data: no database at build.
RUN apt-get update && apt-get install -y --no-install-recommends nodejs npm && rm -rf /var/lib/apt/lists/*
ENV ACTUATE_DASHBOARD_BUILD=require
RUN cargo build --release -p actuate-cli && strip target/release/actuate

FROM debian:bookworm-slim
RUN useradd --create-home --uid 10001 actuate
COPY --from=build /src/target/release/actuate /usr/local/bin/actuate
COPY configs /opt/actuate/configs
WORKDIR /opt/actuate
USER actuate
ENTRYPOINT ["actuate"]
