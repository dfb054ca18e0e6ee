services:
  backend:
    build: .
    volumes:
      - smalab-data:/data
volumes:
  smalab-data:
