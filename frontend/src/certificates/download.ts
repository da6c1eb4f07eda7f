/** Save a Blob under `filename` through a temporary object URL and an <a download>. */
export function saveBlob(blob: Blob, filename: string): void {
  const url = URL.createObjectURL(blob);
  const link = document.createElement("a");
  link.href = url;
  link.download = filename;
  link.hidden = true;
  document.body.append(link);
  link.click();
  link.remove();
  // revoking at once can cancel the download in some browsers
  window.setTimeout(() => URL.revokeObjectURL(url), 60_000);
}
