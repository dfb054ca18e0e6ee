import { defineConfig } from "vite";

// `npm run build` writes dist/, which `smalab serve` serves at /.
// `npx vite` (development) proxies the API to a running `smalab serve`.
export default defineConfig({
  build: { outDir: "dist", emptyOutDir: true, chunkSizeWarningLimit: 1000 },
  server: {
    proxy: {
      "/api": "http://127.0.0.1:8000",
      "/ws": { target: "ws://127.0.0.1:8000", ws: true },
    },
  },
});
