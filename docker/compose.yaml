# docker compose -f docker/compose.yaml up --build
# Models live in the named volume `tdbn-models`: on first start Docker fills it with the image's
# default model; copy more .tdbn files into it (docker compose cp ...) and serve them without a
# restart: docker compose kill -s SIGHUP tdbn (the server reads the directory again).
services:
  tdbn:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: tdbn:latest
    ports:
      - "50051:50051"
    environment:
      # Clients must send "authorization: Bearer <token>" when set; empty disables auth.
      TDBN_AUTH_TOKEN: ${TDBN_AUTH_TOKEN:-}
    volumes:
      - tdbn-models:/opt/tdbn/models
    # The image's entry point serves /opt/tdbn/models on 0.0.0.0:50051; more tdbn-server flags go
    # here, e.g. command: ["--max_sessions=500"].
    stop_signal: SIGTERM
    stop_grace_period: 10s
    init: true
    restart: unless-stopped

volumes:
  tdbn-models:
