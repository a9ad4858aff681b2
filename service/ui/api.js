// The public HTTP API, as the page uses it. Every call answers parsed JSON or throws an ApiError
// whose message names the problem as the service put it ({"detail", "request_id"}).

export class ApiError extends Error {
  constructor(status, detail, requestId) {
    super(ApiError.describe(status, detail));
    this.status = status; this.detail = detail; this.requestId = requestId;
  }
  static describe(status, detail) {
    if (Array.isArray(detail)) return `${status}: ` + detail.map((d) => (d.loc ? `${d.loc}: ${d.msg}` : d.msg)).join('; ');
    return `${status}: ${typeof detail === 'string' ? detail : JSON.stringify(detail)}`;
  }
}

async function answer(response) {
  const text = await response.text();
  let body = text;
  try { body = text ? JSON.parse(text) : null; } catch { /* plain text */ }
  if (!response.ok) throw new ApiError(response.status, body && body.detail !== undefined ? body.detail : body,
                                       response.headers.get('x-request-id'));
  return { body, version: response.headers.get('x-kb-version') };
}

export async function request(method, path, { json, headers = {}, text = false } = {}) {
  const init = { method, headers: { ...headers } };
  if (json !== undefined) { init.body = JSON.stringify(json); init.headers['content-type'] = 'application/json'; }
  const response = await fetch(path, init);
  if (text && response.ok) return { body: await response.text(), version: null };
  return answer(response);
}

export const query = (options) => {
  const q = new URLSearchParams();
  for (const [k, v] of Object.entries(options)) if (v !== undefined && v !== null && v !== '') q.set(k, String(v));
  const s = q.toString();
  return s ? `?${s}` : '';
};

export const infer = (document, options) => request('POST', `/v1/infer${query(options)}`, { json: document });

const NDJSON = 'application/x-ndjson';

// A file upload (video, zip) with progress: fetch cannot report upload progress, XMLHttpRequest can.
// Accept: application/x-ndjson makes the service stream what it perceives, one JSON object a line:
// {"progress": {phase, frames_done, frames_total}}..., then {"result", "kb_version"} or {"error"}.
// onProgress(phase, at): ('upload', share or null), ('sent', null), ('perceive', the progress line).
export function upload(file, options, onProgress, fields = {}) {
  return new Promise((resolve, reject) => {
    const xhr = new XMLHttpRequest();
    xhr.open('POST', `/v1/infer${query(options)}`);
    xhr.setRequestHeader('accept', `${NDJSON}, application/json`);
    xhr.upload.onprogress = (e) => onProgress('upload', e.lengthComputable ? e.loaded / e.total : null);
    xhr.upload.onload = () => onProgress('sent', null);
    const streamed = () => xhr.status === 200 && (xhr.getResponseHeader('content-type') || '').startsWith(NDJSON);
    let read = 0, last = null;
    const lines = () => {   // the complete lines received so far
      const text = xhr.responseText;
      for (let end = text.indexOf('\n', read); end >= 0; end = text.indexOf('\n', read)) {
        const line = JSON.parse(text.slice(read, end)); read = end + 1;
        if (line.progress) onProgress('perceive', line.progress); else last = line;
      }
    };
    xhr.onprogress = () => { if (streamed()) lines(); };
    xhr.onerror = () => reject(new ApiError(0, 'the request failed (network)'));
    xhr.onload = () => {
      const requestId = xhr.getResponseHeader('x-request-id');
      if (streamed()) {
        lines();
        if (last && last.result) resolve({ body: last.result, version: last.kb_version });
        else if (last && last.error) reject(new ApiError(last.error.status, last.error.detail, last.error.request_id || requestId));
        else reject(new ApiError(0, 'the stream ended before the answer'));
        return;
      }
      let body = xhr.responseText;
      try { body = JSON.parse(body); } catch { /* keep text */ }
      if (xhr.status >= 200 && xhr.status < 300) resolve({ body, version: xhr.getResponseHeader('x-kb-version') });
      else reject(new ApiError(xhr.status, body && body.detail !== undefined ? body.detail : body, requestId));
    };
    const form = new FormData();
    form.append('file', file, file.name);
    for (const [name, value] of Object.entries(fields)) form.append(name, value);
    xhr.send(form);
  });
}

export const kb = () => request('GET', '/v1/kb');
export const library = (domain) => request('GET', `/v1/kb/domains/${encodeURIComponent(domain)}/library`);
export const ruleFile = (path) => request('GET', `/v1/kb/files/${path}`, { text: true });
export const check = (files, domain) => request('POST', '/v1/kb/check', { json: { files, ...(domain ? { domain } : {}) } });
export const checkDraft = (files, domain) => request('POST', '/v1/kb/drafts/check', { json: { files, domain } });
export const inferDraft = (files, domain, input, options) =>
  request('POST', `/v1/kb/drafts/infer${query(options)}`, { json: { files, input, ...(domain ? { domain } : {}) } });
export const install = (name, files, token) =>
  request('PUT', `/v1/kb/domains/${encodeURIComponent(name)}`, { json: { files }, headers: { authorization: `Bearer ${token}` } });
export const session = (id) => request('GET', `/v1/sessions/${encodeURIComponent(id)}`);
export const newSession = (options) => request('POST', '/v1/sessions', { json: options });
export const append = (id, body) => request('POST', `/v1/sessions/${encodeURIComponent(id)}/events`, { json: body });
