/// <reference types="vitest/config" />
import react from "@vitejs/plugin-react";
import { defineConfig } from "vite";

// `npm run dev` proxies /api to the backend; GAUSSLAB_API_URL points it elsewhere.
const apiUrl = process.env.GAUSSLAB_API_URL ?? "http://127.0.0.1:8000";

// The API serves dist/ at "/" and dist/assets at "/assets": keep base and assetsDir as they are.
export default defineConfig({
  plugins: [react()],
  base: "/",
  build: {
    outDir: "dist",
    assetsDir: "assets",
    // plotly.js is one large, already-minified chunk
    chunkSizeWarningLimit: 5000,
  },
  server: {
    proxy: {
      "/api": apiUrl,
    },
  },
  test: {
    environment: "node",
    include: ["src/**/*.test.ts"],
  },
});
