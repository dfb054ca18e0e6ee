services:
  backend:
    build: .
    image: smalab-backend
    ports:
      - "8000:8000"   # the API, the panel and the 3D view (/view/; viser itself listens on loopback only)
    environment:
      SMALAB_AUTH_TOKEN: ${SMALAB_AUTH_TOKEN:?set SMALAB_AUTH_TOKEN (16+ characters) for a server beyond loopback}
      SMALAB_SIM_SPEED: ${SMALAB_SIM_SPEED:-1}
    volumes:
      - smalab-data:/data
    restart: unless-stopped
volumes:
  smalab-data:
