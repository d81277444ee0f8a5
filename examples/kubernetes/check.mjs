// Checks a manifest against the Kubernetes API schemas, offline:
//   cd "$(mktemp -d)" && npm install kubernetes-models@5 js-yaml@4
//   node /path/to/examples/kubernetes/check.mjs /path/to/examples/kubernetes/sweep-job.yaml
// (kubectl apply --dry-run=client needs an API server for its schemas.)
import fs from "node:fs";
import yaml from "js-yaml";
import { Job } from "kubernetes-models/batch/v1";
import { PersistentVolumeClaim } from "kubernetes-models/v1";
const kinds = { "batch/v1/Job": Job, "v1/PersistentVolumeClaim": PersistentVolumeClaim };
let n = 0;
for (const doc of yaml.loadAll(fs.readFileSync(process.argv[2], "utf8"))) {
  const K = kinds[`${doc.apiVersion}/${doc.kind}`];
  if (!K) throw new Error(`no schema for ${doc.apiVersion} ${doc.kind}`);
  new K(doc).validate();
  console.log(`ok: ${doc.kind} ${doc.metadata.name}`);
  n++;
}
console.log(`${n} objects valid against the Kubernetes schemas (kubernetes-models)`);
