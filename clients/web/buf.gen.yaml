# `npm run generate`: TypeScript for caricshop.v1 from ../../proto, by the
# protoc-gen-es in node_modules (no remote plugins: only npm is reachable).
version: v2
plugins:
  - local: node_modules/.bin/protoc-gen-es
    out: src/gen
    opt:
      - target=ts
      - import_extension=none
clean: true
