// How the page talks to the service: request() with relative URLs (the page works under any
// prefix the service is mounted at), sending the admin token only where a route asks for it.

const $ = (id) => document.getElementById(id);
const TOKEN_KEY = "traffic-rules.token";

// The admin token lives in the page (the field) and this tab's sessionStorage, never in a URL
// the server sees: a #token= fragment is read once and removed (fragments are not sent).
function token() {
  const value = $("token").value.trim();
  try { sessionStorage.setItem(TOKEN_KEY, value); } catch { /* private mode */ }
  return value;
}

export function takeTokenFromAddress() {
  const fragment = new URLSearchParams(location.hash.slice(1));
  const query = new URLSearchParams(location.search);
  let stored = "";
  try { stored = sessionStorage.getItem(TOKEN_KEY) ?? ""; } catch { /* private mode */ }
  $("token").value = fragment.get("token") ?? stored;
  if (fragment.has("token")) token();
  // A ?token= is not used (it has already reached the server, which redacts it from its log),
  // but it is taken out of the address bar so that it is not bookmarked or shared.
  if (!fragment.has("token") && !query.has("token")) return;
  fragment.delete("token");
  query.delete("token");
  history.replaceState(null, "", location.pathname + (query.size ? `?${query}` : "") +
    (fragment.size ? `#${fragment}` : ""));
}

// {ok, status, data}: data is the JSON body, or {detail} where the body is not JSON.
export async function request(method, path, body, admin = false) {
  const headers = body ? {"Content-Type": "application/json"} : {};
  if (admin && token()) headers.Authorization = `Bearer ${token()}`;
  const r = await fetch(path, {method, headers, body: body ? JSON.stringify(body) : undefined});
  const data = await r.json().catch(() => ({detail: `${r.status} ${r.statusText}`}));
  return {ok: r.ok, status: r.status, data};
}
